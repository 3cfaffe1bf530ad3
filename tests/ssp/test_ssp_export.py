"""SSP export: a scenario of FMUs exported with ``cosim.scenario.ssp_export.export_ssp`` runs in
libcosim (libcosimpy ``CosimExecution.from_ssp_file``), ecos (ecospy
``EcosSimulation(ssp_path=...)``) and fmpy's SSP simulation to cosim's own numbers.

The scenario: lag1 and lag2 (Lag) in a loop, ``lag2.x -> lag1.u`` through a
:class:`cosim.ssp.transform.LinearTransformation` (exported as
``ssc:LinearTransformation``), and a gain (Gain, direct feedthrough) reading lag1.x.
The lags have no direct feedthrough, so libcosim's and ecos's scheme (every FMU
stepped with the inputs of the previous exchange) and cosim's Gauss-Seidel coincide on
them: ``atol = 1e-12`` (observed 1e-16).  libcosim reads the gain's output after the
step with the step's input, ``k x1(t_k)`` at ``t_{k+1}`` (cosim's value at ``t_k``); ecos
reads it after passing on the new input, ``k x1(t_{k+1})`` (cosim's value at ``t_{k+1}``).
fmpy applies neither parameter bindings nor linear transformations and feeds 0.0 over
the first step (tests/ssp/test_ssp_fmpy.py): its test exports a loop without a
transformation, starting at 0, and passes the exported parameter sets to
``simulate_ssp``.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import ParameterSet, read_ssd, read_ssv
from lxml import etree

import cosim
import ssp_systems as S
from cosim.scenario.ssp_export import OSP_NS, PARAMETER_SET, export_ssp
from cosim.ssp.read import read_ssp
from cosim.ssp.transform import REFERENCE
from cosim.ssp.xml import NS
from optional_tools import import_ecospy

N = round(S.STOP / S.STEP)
K = 2.0


def loop_doc(fmus, x0=(S.X1_0, S.X2_0), d1=0.0, transformation=True) -> dict:
    comps = {"lag1": {"fmu": str(fmus["Lag"]), "parameters": {"tau": S.TAU1, "x0": x0[0],
                                                               "d": d1}},
             "lag2": {"fmu": str(fmus["Lag"]), "parameters": {"tau": S.TAU2, "x0": x0[1]}},
             "gain": {"fmu": str(fmus["Gain"]), "parameters": {"k": K}}}
    conns = ["lag1.x -> gain.u", "lag1.x -> lag2.u"]
    if transformation:
        comps["fb"] = {"class": REFERENCE, "parameters": {"factor": S.FACTOR, "offset": S.OFFSET}}
        conns += ["lag2.x -> fb.u", "fb.y -> lag1.u"]
    else:
        conns += ["lag2.x -> lag1.u"]
    # compiled = false: 200 steps do not pay the compiled loop's JIT compilation
    return {"title": "exported loop", "simulation": {"start": 0.0, "stop": S.STOP,
                                                     "step": S.STEP, "compiled": False},
            "components": comps, "connections": conns}


@pytest.fixture(scope="module")
def exported(ssp_fmus, tmp_path_factory):
    """The scenario, cosim's result and the exported archive."""
    folder = tmp_path_factory.mktemp("export")
    scenario = cosim.Scenario.from_dict(loop_doc(ssp_fmus), base_dir=folder)
    result = scenario.run(plots=False)
    return scenario, result, export_ssp(scenario, folder / "loop.ssp")


def cosim_values(result) -> np.ndarray:
    return np.column_stack([result["lag1.x"], result["lag2.x"], result["gain.y"]])


def test_export_is_valid_ssp_with_the_fmus_packed(exported):
    scenario, _, report = exported
    assert report.components == ["lag1", "lag2", "gain"]
    assert report.left_out == []
    with zipfile.ZipFile(report.path) as zf:
        assert sorted(zf.namelist()) == [
            "SystemStructure.ssd", "resources/Gain.fmu", "resources/Lag.fmu",
            "resources/gain.ssv", "resources/lag1.ssv", "resources/lag2.ssv"]
    ssd = read_ssd(str(report.path), validate=True)   # fmpy's reader validates it too
    assert [c.name for c in ssd.system.elements] == ["lag1", "lag2", "gain"]
    with zipfile.ZipFile(report.path) as zf:
        root = etree.fromstring(zf.read("SystemStructure.ssd"))
    (lt,) = root.iterfind(".//ssd:Connection/ssc:LinearTransformation", NS)
    assert lt.getparent().attrib == {"startElement": "lag2", "startConnector": "x",
                                     "endElement": "lag1", "endConnector": "u"}
    assert (float(lt.get("factor")), float(lt.get("offset"))) == (S.FACTOR, S.OFFSET)
    assert read_ssv(str(report.path), "resources/lag1.ssv").name == PARAMETER_SET
    # read back by cosim: the same numbers, the transformation as a component again
    again = cosim.load_scenario(report.path)
    np.testing.assert_array_equal(again.run(plots=False)["lag1.x"],
                                  scenario.run(plots=False)["lag1.x"])


def run_libcosim(path) -> np.ndarray:
    """``lag1.x, lag2.x, gain.y`` after each of the N steps of libcosim on ``path``, the
    step taken from the archive's OSP annotation."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    ref = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
           for n, i in index.items()}
    got = np.empty((N, 3))
    for k in range(N):
        assert execution.step()
        got[k] = [observer.last_real_values(index[c], [ref[c][v]])[0]
                  for c, v in (("lag1", "x"), ("lag2", "x"), ("gain", "y"))]
    assert execution.status().current_time == round(S.STOP * 1e9)
    return got


def test_export_runs_in_libcosim_to_cosims_numbers(exported):
    _, result, report = exported
    got = run_libcosim(report.path)
    want = cosim_values(result)
    assert np.ptp(want[:, 0]) > 0.1 and np.ptp(want[:, 1]) > 0.1
    np.testing.assert_allclose(got[:, :2], want[1:, :2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 2], want[:-1, 2], rtol=0, atol=1e-12)


def test_a_slower_component_runs_in_libcosim_to_cosims_numbers(ssp_fmus, tmp_path):
    """lag1 sampled every 2 steps (``sample_period = 0.02``, its outputs held between):
    exported as ``osp:StepSizeHint``, which libcosim honours."""
    doc = loop_doc(ssp_fmus)
    doc["components"]["lag1"]["sample_period"] = 2 * S.STEP
    scenario = cosim.Scenario.from_dict(doc, base_dir=tmp_path)
    want = cosim_values(scenario.run(plots=False))
    assert want[1, 0] == want[0, 0] != want[2, 0]   # held over its period
    path = export_ssp(scenario, tmp_path / "x.ssp").path
    got = run_libcosim(path)
    np.testing.assert_allclose(got[:, :2], want[1:, :2], rtol=0, atol=1e-12)
    # read back by cosim, the hint is the component's sample period again
    again = cosim.load_scenario(path)
    assert again.document["components"]["lag1"]["sample_period"] == 2 * S.STEP
    np.testing.assert_array_equal(cosim_values(again.run(plots=False)), want)


def test_export_runs_in_ecos_to_cosims_numbers(exported):
    ecospy = import_ecospy()
    _, result, report = exported
    ecospy.EcosLib.set_log_level("warn")
    sim = ecospy.EcosSimulation(ssp_path=str(report.path), step_size=S.STEP)
    try:
        sim.init(parameter_set=PARAMETER_SET)   # ecos applies the sets of this name
        names = ("lag1::x", "lag2::x", "gain::y")
        initial = [sim.get_real(n) for n in names]
        got = np.empty((N, 3))
        for k in range(N):
            sim.step()
            got[k] = [sim.get_real(n) for n in names]
        sim.terminate()
    finally:
        sim.free()
    want = cosim_values(result)
    np.testing.assert_allclose(initial, want[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(got, want[1:], rtol=0, atol=1e-12)
    # without naming the set, ecos applies no binding: the FMUs' own start values (0)
    plain = ecospy.EcosSimulation(ssp_path=str(report.path), step_size=S.STEP)
    try:
        plain.init()
        assert [plain.get_real(n) for n in names] == [0.0, 0.0, 0.0]
        plain.terminate()
    finally:
        plain.free()


def test_export_runs_in_fmpy_to_cosims_numbers(ssp_fmus, tmp_path):
    doc = loop_doc(ssp_fmus, x0=(0.0, 0.0), d1=1.0, transformation=False)
    scenario = cosim.Scenario.from_dict(doc, base_dir=tmp_path)
    want = scenario.run(plots=False)
    path = export_ssp(scenario, tmp_path / "loop.ssp").path
    # fmpy applies one parameter set named by component paths: the exported ones, renamed
    params = ParameterSet(name="all")
    for name in ("lag1", "lag2", "gain"):
        for p in read_ssv(str(path), f"resources/{name}.ssv").parameters:
            p.name = f"{name}.{p.name}"
            params.parameters.append(p)
    got = simulate_ssp(str(path), stop_time=S.STOP, step_size=S.STEP, parameter_set=params)
    assert len(got) == N
    for column in ("lag1.x", "lag2.x"):
        assert np.ptp(got[column]) > 0.1
        np.testing.assert_allclose(got[column], want[column][1:], rtol=0, atol=1e-12)
    # the gain's output is read after its step with the step's input: cosim's at t_k
    np.testing.assert_allclose(got["gain.y"], want["gain.y"][:-1], rtol=0, atol=1e-12)


def test_python_components_and_effects_are_left_out_one_line_each(ssp_fmus, tmp_path):
    doc = loop_doc(ssp_fmus)
    doc["components"]["push"] = {"source": "expression", "expression": "sin(t)"}
    doc["components"]["gain2"] = {"fmu": str(ssp_fmus["Gain"])}
    doc["connections"] += ["push.y -> gain2.u",
                           {"from": "lag2.x", "to": "gain.u", "delay": 0.02}]
    doc["connections"].remove("lag1.x -> gain.u")
    doc["components"]["lag1"]["computation_delay"] = 0
    doc["simulation"]["ordering"] = "jacobi"
    report = export_ssp(cosim.Scenario.from_dict(doc, base_dir=tmp_path), tmp_path / "x.ssp")
    assert report.left_out == [
        "push: left out: a Python component (source 'expression') has no FMU to pack; "
        "its connections are left out too: push.y -> gain2.u",
        "connection 'lag2.x -> gain.u': delay of 2 steps has no SSP equivalent: exported "
        "without it",
        "simulation.ordering = 'jacobi': SSP names no master algorithm: exported without it",
    ]
    imported = read_ssp(report.path)
    assert sorted(imported.doc["components"]) == ["gain", "gain2", "lag1",
                                                  "lag1__u__transform", "lag2"]
    assert "lag2.x -> gain.u" in imported.doc["connections"]


def test_imported_system_exported_again_runs_to_the_same_numbers(loop_system, tmp_path):
    """The hand-written nested system, imported and exported: one flat system (names
    ``sub__gain``), the unit conversion and the transformation as linear
    transformations of its connections; read back, bit for bit the same run."""
    first = cosim.load_scenario(loop_system["ssd"])
    report = export_ssp(first, tmp_path / "flat.ssp")
    assert report.left_out == []
    with zipfile.ZipFile(report.path) as zf:
        root = etree.fromstring(zf.read("SystemStructure.ssd"))
    maps = {(c.get("startElement"), c.get("endElement")): (float(lt.get("factor")),
                                                          float(lt.get("offset")))
            for c in root.iterfind(".//ssd:Connection", NS)
            for lt in c.iterfind("ssc:LinearTransformation", NS)}
    assert maps == {("lag1", "sub__gain"): (S.MM_PER_M, 0.0),
                    ("sub__lag2", "lag1"): (S.FACTOR, S.OFFSET)}
    np.testing.assert_array_equal(cosim.load_scenario(report.path).run(plots=False).data,
                                  first.run(plots=False).data)


def test_sample_period_as_step_size_hint_and_options_left_out(ssp_fmus, tmp_path):
    doc = loop_doc(ssp_fmus)
    doc["components"]["lag1"].update(sample_period=0.02, computation_delay=1)
    doc["components"]["lag2"].update(sample_period=0.04, jitter=0.02)
    report = export_ssp(cosim.Scenario.from_dict(doc, base_dir=tmp_path), tmp_path / "x.ssp")
    assert report.left_out == [
        "lag1: computation_delay = 1 has no SSP equivalent: exported without it",
        "lag2: jitter = 0.02 has no SSP equivalent: exported without it"]
    with zipfile.ZipFile(report.path) as zf:
        root = etree.fromstring(zf.read("SystemStructure.ssd"))
    hints = {c.get("name"): h.get("value") for c in root.iterfind(".//ssd:Component", NS)
             for h in c.iterfind(f"ssd:Annotations/ssc:Annotation/{{{OSP_NS}}}StepSizeHint",
                                 NS)}
    assert hints == {"lag1": "0.02", "lag2": "0.04"}
