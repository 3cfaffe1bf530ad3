"""SSP import: the Loop system written by hand (tests/ssp/ssp_systems.py: three FMUs,
a nested system, a system-level parameter set, an inline parameter set, a mapped
parameter set, a unit conversion and a linear transformation) through
``cosim.load_scenario``, against the exact solution of the sampled-data loop.

Tolerance: ``atol = 1e-8`` against the exact solution (the lags' embedded solver
integrates to a relative 1e-8; observed about 1e-11); the ``.ssp`` and the ``.ssd``
forms, and the TOML written from them, give the same numbers bit for bit.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import pickle

import numpy as np
import pytest

import cosim
import ssp_systems as S
from cosim.master.compiled import CompiledStepper
from cosim.ssp.read import flat_name, read_ssp
from cosim.ssp.to_toml import write_scenario_toml


def states(result) -> np.ndarray:
    return np.column_stack([result["lag1.x"], result["sub__lag2.x"]])


def test_hand_written_system_matches_the_exact_solution(loop_system):
    result = cosim.load_scenario(loop_system["ssd"]).run(plots=False)
    np.testing.assert_array_equal(result.time, np.arange(201) * S.STEP)
    want = S.loop_reference()
    np.testing.assert_allclose(states(result), want, rtol=0, atol=1e-8)
    # each feature changes the numbers: without the transformation, the unit
    # conversion, or the parameter sets, the loop would be far from what ran
    for changed in (S.loop_reference(transformation=False), S.loop_reference(units=False),
                    S.loop_reference(x0=(0.0, 0.0))):
        assert np.abs(changed - want).max() > 0.05
    # the gain's input is lag1.x in mm (1000 x), its output k * that
    np.testing.assert_allclose(result["sub__gain.y"], S.K_GAIN * S.MM_PER_M * result["lag1.x"],
                               rtol=1e-15, atol=0)


def test_imported_document_names_each_ssp_element(loop_system):
    imported = read_ssp(loop_system["ssd"])
    c = imported.doc["components"]
    assert c["lag1"]["parameters"] == {"tau": S.TAU1, "x0": S.X1_0, "d": S.D1}
    assert c["sub__gain"]["parameters"] == {"k": S.K_GAIN}
    assert c["sub__lag2"]["parameters"] == {"tau": S.TAU2, "x0": S.X2_0}   # "T" mapped to tau
    assert c["lag1__u__transform"]["parameters"] == {"factor": S.FACTOR, "offset": S.OFFSET}
    assert c["sub__gain__u__transform"]["parameters"] == {"factor": S.MM_PER_M, "offset": 0.0}
    assert imported.doc["simulation"] == {"start": 0.0, "stop": S.STOP, "step": S.STEP}
    assert imported.names["sub__lag2"] == "sub.lag2"


def test_archive_and_unpacked_system_give_the_same_numbers(loop_system):
    a = cosim.load_scenario(loop_system["ssp"])
    b = cosim.load_scenario(loop_system["ssd"])
    assert cosim.load_scenario(loop_system["ssp"]).key() == a.key()  # unpacked once, stable
    np.testing.assert_array_equal(a.run(plots=False).data, b.run(plots=False).data)
    again = pickle.loads(pickle.dumps(a))
    assert again.key() == a.key()


@pytest.mark.parametrize("form", ["ssp", "ssd"])
def test_toml_written_from_ssp_runs_to_the_same_numbers(loop_system, tmp_path, form):
    out = write_scenario_toml(loop_system[form], tmp_path / "scen" / "loop.toml")
    assert "[components.sub__lag2]  # SSP: sub.lag2\n" in out.read_text()
    scenario = cosim.load_scenario(out)
    if form == "ssp":  # the archive's FMUs are copied beside the TOML file
        assert all(p.parent == out.parent / "loop_fmus"
                   for p in (tmp_path / "scen").rglob("*.fmu"))
    want = cosim.load_scenario(loop_system[form]).run(plots=False).data
    np.testing.assert_array_equal(scenario.run(plots=False).data, want)
    with pytest.raises(cosim.errors.ConfigError, match="exists already; use --force"):
        write_scenario_toml(loop_system[form], out)


def test_overrides_apply_to_an_ssp_system(loop_system):
    scenario = cosim.load_scenario(loop_system["ssd"], {"simulation.stop": 1.0,
                                                        "components.lag1.parameters.x0": 0.0})
    result = scenario.run(plots=False)
    want = S.loop_reference(n_steps=100, x0=(0.0, S.X2_0))
    np.testing.assert_allclose(states(result), want, rtol=0, atol=1e-8)


def edited_loop(tmp_path, fmus, *edits: tuple[str, str]):
    """The Loop system with each ``(old, new)`` of ``edits`` replaced in Loop.ssd."""
    ssd = S.write_loop(tmp_path, fmus["Lag"], fmus["Gain"])
    text = ssd.read_text()
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    ssd.write_text(text)
    return ssd


def test_binding_order_prefix_units_and_value_mapping(tmp_path, ssp_fmus):
    """lag1's own binding (tau = 0.3) is overridden by the system's params.ssv (0.5); the
    system ``sub``'s binding with ``prefix="lag2."`` (tau = 300 ms) overrides lag2's own
    (T = 0.25 s through lag2.ssm) and is converted to the variable's unit s; an inline
    parameter mapping's linear transformation doubles gain's k."""
    ssd = edited_loop(
        tmp_path, ssp_fmus,
        ('<ssd:Component name="lag1" source="resources/Lag.fmu">',
         '<ssd:Component name="lag1" source="file:resources/Lag.fmu" '
         'implementation="CoSimulation">'),
        ('<ssc:Real unit="m"/></ssd:Connector>\n        </ssd:Connectors>',
         '<ssc:Real unit="m"/></ssd:Connector>\n        </ssd:Connectors>'
         '<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
         '<ssv:ParameterSet version="1.0" name="own"><ssv:Parameters>'
         '<ssv:Parameter name="tau"><ssv:Real value="0.3"/></ssv:Parameter>'
         '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
         '</ssd:ParameterBindings>'),
        ('<ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>\n'
         '        </ssd:Connectors>',
         '<ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>\n'
         '        </ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding prefix="lag2.">'
         '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="sub"><ssv:Parameters>'
         '<ssv:Parameter name="tau"><ssv:Real value="300" unit="ms"/></ssv:Parameter>'
         '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
         '</ssd:ParameterBindings>'),
        ('</ssv:ParameterSet>\n                </ssd:ParameterValues>',
         '</ssv:ParameterSet>\n                </ssd:ParameterValues><ssd:ParameterMapping>'
         '<ssm:ParameterMapping version="1.0"><ssm:MappingEntry source="k" target="k">'
         '<ssc:LinearTransformation factor="2.0"/></ssm:MappingEntry></ssm:ParameterMapping>'
         '</ssd:ParameterMapping>'),
        ('<ssc:Unit name="m">', '<ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>'
         '<ssc:Unit name="ms"><ssc:BaseUnit s="1" factor="0.001"/></ssc:Unit><ssc:Unit name="m">'))
    c = read_ssp(ssd).doc["components"]
    assert c["lag1"]["parameters"]["tau"] == S.TAU1
    assert c["lag1"]["interface"] == "co-simulation"
    assert c["sub__lag2"]["parameters"]["tau"] == pytest.approx(0.3, rel=1e-15)
    assert c["sub__gain"]["parameters"]["k"] == 2.0 * S.K_GAIN


def test_a_system_without_a_step_asks_for_one(tmp_path, ssp_fmus):
    ssd = edited_loop(tmp_path, ssp_fmus, (
        f'<osp:FixedStepAlgorithm baseStepSize="{S.STEP!r}"/>', ""))
    with pytest.raises(cosim.errors.ConfigError) as info:
        cosim.load_scenario(ssd)
    assert str(info.value).startswith(f"{ssd}: simulation")
    assert "step" in str(info.value)
    result = cosim.load_scenario(ssd, {"simulation.step": S.STEP}).run(plots=False)
    np.testing.assert_allclose(states(result), S.loop_reference(), rtol=0, atol=1e-8)


def test_compiled_loop_runs_an_imported_system_bit_for_bit(loop_system):
    """The transformation components have a compiled kernel: the imported system runs in
    the compiled engine (docs/master.md, "The engine") to the numbers of the interpreted
    engine, which calls their Python methods back."""
    pytest.importorskip("numba")
    compiled = cosim.load_scenario(loop_system["ssd"], {"simulation.compiled": True})
    master = compiled.build_master()
    master.initialize()
    assert type(master._stepper) is CompiledStepper and not master._stepper.interpreted
    master.advance()
    master.terminate()
    result = master.result()
    python = cosim.load_scenario(loop_system["ssd"], {"simulation.compiled": False})
    np.testing.assert_array_equal(result.data, python.run(plots=False).data)


def test_an_archive_is_unpacked_once_into_the_ssp_cache(loop_system):
    imported = read_ssp(loop_system["ssp"])
    root = pathlib.Path(os.environ["COSIM_SSP_CACHE"])
    assert imported.base_dir.parent == root
    assert imported.base_dir.name == hashlib.sha256(loop_system["ssp"].read_bytes()).hexdigest()
    assert read_ssp(loop_system["ssp"]).doc == imported.doc


def test_suppressed_unit_conversion_and_an_undriven_top_level_input(tmp_path, ssp_fmus):
    """``suppressUnitConversion="true"`` connects m to mm as it is (no transformation
    component); lag1.u fed by an input of the top-level system, which nothing drives,
    is left unconnected with its start value (the FMU's, 0): lag1 then decays freely."""
    ssd = edited_loop(
        tmp_path, ssp_fmus,
        ('endConnector="in"/>', 'endConnector="in" suppressUnitConversion="true"/>'),
        ('<ssd:System name="Loop">', '<ssd:System name="Loop"><ssd:Connectors>'
         '<ssd:Connector name="w" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>'),
        ('<ssd:Connection startElement="sub" startConnector="out" endElement="lag1"',
         '<ssd:Connection startConnector="w" endElement="lag1"'),
        (f'<ssc:LinearTransformation factor="{S.FACTOR!r}" offset="{S.OFFSET!r}"/>', ""))
    doc = read_ssp(ssd).doc
    assert doc["connections"] == ["lag1.x -> sub__gain.u", "sub__gain.y -> sub__lag2.u"]
    result = cosim.Scenario.from_dict(doc).run(plots=False)
    t = result.time
    np.testing.assert_allclose(result["lag1.x"], S.X1_0 * np.exp(-t / S.TAU1), rtol=1e-7)
    np.testing.assert_allclose(result["sub__gain.y"], S.K_GAIN * result["lag1.x"], rtol=1e-15)


def test_flat_names():
    assert flat_name(("sub", "gain")) == "sub__gain"
    assert flat_name(("my comp", "x.y")) == "my_comp__x_y"
    assert flat_name(("1st",)) == "_1st"


def test_model_exchange_implementation(tmp_path, ssp_fmus):
    """``implementation="ModelExchange"`` runs the FMU through the Model Exchange wrapper:
    sub.lag2 then integrates with the default integrator (CVode, rtol 1e-8, restarted at
    every step, since its input changes at every step: its local errors of ~rtol add up to
    3e-7 over the 50 steps) or RK45 (within 1e-7)."""
    ssd = edited_loop(tmp_path, ssp_fmus, (
        '<ssd:Component name="lag2" source="resources/Lag.fmu">',
        '<ssd:Component name="lag2" source="resources/Lag.fmu" implementation="ModelExchange">'))
    scenario = cosim.load_scenario(ssd, {"simulation.stop": 0.5})
    assert scenario.document["components"]["sub__lag2"]["interface"] == "model-exchange"
    np.testing.assert_allclose(states(scenario.run(plots=False)), S.loop_reference(50),
                               rtol=0, atol=5e-7)
    rk45 = scenario.with_overrides({"components.sub__lag2.integrator": {"method": "RK45"}})
    np.testing.assert_allclose(states(rk45.run(plots=False)), S.loop_reference(50),
                               rtol=0, atol=1e-7)
